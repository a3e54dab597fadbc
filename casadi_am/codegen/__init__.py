"""``casadi-am codegen``: C for the allocator, the whole controller step or the MPC step, in a
folder of its own, and its check against the model.

Generating, building and loading are :mod:`casadi_am.native`'s (the compiled loop and the
generated MPC controller use them too); this package adds the checks that need closed-loop
runs (:mod:`.check`) and the microcontroller build (:mod:`.mcu`).
"""

from ..exceptions import CodegenError, OutputNotEmptyError
from ..native.build import CompiledStep, build, load
from ..native.generate import generate
from ..native.options import CodegenOptions, GeneratedCode
from .check import CheckReport, check, max_difference, random_inputs

__all__ = [
    "CheckReport",
    "CodegenError",
    "CodegenOptions",
    "CompiledStep",
    "GeneratedCode",
    "OutputNotEmptyError",
    "build",
    "check",
    "generate",
    "load",
    "max_difference",
    "random_inputs",
]
