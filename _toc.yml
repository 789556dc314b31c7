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
        sections:
          - file: book/06b-six-rss          # the thesis's Sec. 6.3, a section of Chapter 6
          - file: book/06c-describing-a-mechanism   # the 3-RPR, added step by step (issue 14)
      - file: book/07-trajectory-tracking-control
      - file: book/08-conclusion
  - caption: Beyond the thesis
    chapters:
      - file: book/09-beyond-control      # issue 15: operational-space and predictive control, a real closed loop
      - file: book/10-identification      # issue 24: the dynamic parameters from measured motion and forces
  - caption: Appendices
    chapters:
      - file: book/a-parameters
      - file: book/b-compilers-and-engines
      - file: book/c-integrators
      - file: book/d-conventions
      - file: book/e-ledger
  - caption: API reference
    chapters:
      - file: book/api/architecture
      - file: book/api/pmdyn
      - file: book/api/description
      - file: book/api/mechanisms
      - file: book/api/symbolic
      - file: book/api/codegen
      - file: book/api/ode
      - file: book/api/kinematics
      - file: book/api/formulations
      - file: book/api/simulation
      - file: book/api/control
      - file: book/api/identification
      - file: book/api/viz
      - file: book/api/peers
      - file: book/api/support
  - caption: Back matter
    chapters:
      - file: book/glossary
      - file: book/references
