format: jb-book
root: book/index
parts:
  - caption: Chapters
    numbered: true
    chapters:
      - file: book/01_gym_setup
      - file: book/02_qtables
      - file: book/03_bellman
      - file: book/04_tabular
      - file: book/05_dqn
      - file: book/06_reliable
      - file: book/07_swing
      - file: book/08_tuning
  - caption: After the book
    chapters:
      - file: book/next
  - caption: Reference
    chapters:
      - file: book/measuring
      - file: book/reproducing
      - file: book/teaching
      - file: book/glossary
      - file: book/api/index
        sections:
          - file: book/api/gym_setup
          - file: book/api/qtable
          - file: book/api/bellman
          - file: book/api/tabular
          - file: book/api/dqn
          - file: book/api/swing
          - file: book/api/tune
          - file: book/api/experiments
          - file: book/api/cli
      - file: book/bibliography
