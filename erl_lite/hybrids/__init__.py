"""The hybrids: CEM and CEM-TD3 (cem_rl.py), and the thesis' scheme, eTD3 and CEM-SAC
(erl.py)."""
