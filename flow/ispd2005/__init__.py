"""ISPD2005 designs, as the flow places them (in their MMS form):

`sources` (contest URLs) -> `fetch` (download, check) -> `unpack` (safe tar) -> `mms` (the conversion and
the paper's counts) -> `detect` (original format or not) -> `select` (which form `flow run` places).
"""
