"""pmdyn.codegen: jointly CSE'd kernels (compiled C or plain Python), cached on disk by content hash."""

from .kernel import BACKENDS, Block, Kernel, compiler, generate, lower
from .sizes import code_size

__all__ = ["BACKENDS", "Block", "Kernel", "code_size", "compiler", "generate", "lower"]
