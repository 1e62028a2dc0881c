# Thin aliases over the README's commands.
.PHONY: setup demo test bench book

setup:
	python -m pip install -r requirements.txt

demo:
	python -m erl_lite run td3 Pendulum-v1 --steps 15000 --seed 0 --out runs/td3-pendulum

test:
	python -m ruff check . && python -m pytest -q --nbmake tests book

book:
	jupyter-book build .

bench:
	python benchmarks/throughput.py
	python benchmarks/population.py
