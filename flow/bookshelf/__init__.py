"""Bookshelf I/O."""

from flow.bookshelf.reader import read_design, read_pl, read_placement
from flow.bookshelf.writer import write_design, write_pl

__all__ = ["read_design", "read_placement", "read_pl", "write_design", "write_pl"]
