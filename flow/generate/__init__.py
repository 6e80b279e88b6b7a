"""Generated designs: geometry (rows, macros, packed cells, pads), then nets drawn around it.

`geometry` -> `nets` -> `generator` (assembles and writes a design with its hidden reference).
"""

from flow.generate.generator import generate_design, generate_to, write_generated

__all__ = ["generate_design", "generate_to", "write_generated"]
