# Table of contents (Jupyter Book 1.x, sphinx-external-toc). List only chapters with real content:
# one notebook per thesis chapter or appendix, book/NN-topic.ipynb, in thesis order.
format: jb-book
root: book/index
parts:
  - caption: Chapters
    numbered: true
    chapters:
      - file: book/01-introduction
      - file: book/02-lagrangian-formulation
      - file: book/03-kinematics
      - file: book/04-configuration-actuator-task-space
      - file: book/05-extended-configuration-space
      - file: book/06-comparison-of-formulations
      - file: book/06b-six-rss
      - file: book/07-trajectory-tracking-control
  - caption: Appendices
    chapters:
      - file: book/b-compilers-and-engines
  - caption: Back matter
    chapters:
      - file: book/references
