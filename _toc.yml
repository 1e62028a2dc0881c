# Table of contents. The chapters of part II (the evolutionary half) are added as they land.
format: jb-book
root: book/preface
parts:
  - caption: Getting started
    chapters:
      - file: book/running
  - caption: "Part I: Reinforcement learning for continuous control"
    chapters:
      - file: book/01_continuous_control
      - file: book/02_policy_gradient
      - file: book/03_deterministic_policy_gradient
      - file: book/04_td3
  - caption: Back matter
    chapters:
      - file: book/references
