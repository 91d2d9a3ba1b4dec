format: jb-book
root: book/index
parts:
  - caption: Chapters
    numbered: true
    chapters:
      - file: book/01_gym_setup
      - file: book/02_qtables
      - file: book/03_bellman
  - caption: Reference
    chapters:
      - file: book/api/index
        sections:
          - file: book/api/gym_setup
          - file: book/api/qtable
          - file: book/api/bellman
