"""The built-in placer's operators, one module each (DREAMPlace's op layout); `backend.pick_backend` is the one
place a stage's backend is chosen (from PlacerParams.kernels and the problem's size), and the stage hands it
down. Each module holds its numba kernel and, where tests/placer compares against it, its reference path.

Global placement: `wirelength` (weighted-average wirelength: torch, the GPU path, and numba) and `density`
(electrostatic density: the scatter and gather on torch or numba, the Poisson solve by `dct`) and `vector`
(Nesterov's points and the preconditioned gradient: torch, the reference and GPU path, and numba).
Legalization: `abacus` (the row search: the Python loop, the reference, and numba) on `segments`.
Detailed placement, on `cellnets` (the cells' nets and (cell, net) pairs), numpy reference and numba each:
`net_bbox` (the others' bbox, HPWL), `independent` (Luby's sets), `rows` (the row order), `shift` (the
breakpoints' median, the x gain), `pair_cost` (global moves and swaps), `ism` (independent-set matching's
costs); `reorder` (sequential windows) is numba alone, its Python source its reference. `jit` compiles the
kernels (numba is a dependency).
"""
