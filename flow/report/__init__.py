"""`flow report`: one HTML page a person reads about a runs folder or a table (flow/templates/report.html.j2).

source: what the report covers; seeds: a seed folder as read back; designs: the placed design found again
(hash-checked); images: data URIs or files beside; pictures, provenance: the sections; build: the whole page.
"""

from flow.report.build import Report, build_report

__all__ = ["Report", "build_report"]
