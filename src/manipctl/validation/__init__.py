"""Cross-checks of manipctl's models against independent simulators (test-time tools).

:mod:`manipctl.validation.mujoco_model` builds the same arm, with its DC motor drives, in MuJoCo (a test
dependency, imported lazily). docs/validation.md states what is checked and the agreement measured.
"""
