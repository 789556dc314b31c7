"""pmdyn.codegen: jointly CSE'd kernels (compiled C or plain Python), cached on disk by content hash."""

from .kernel import BACKENDS, Block, Kernel, compiler, generate, lower

__all__ = ["BACKENDS", "Block", "Kernel", "compiler", "generate", "lower"]
