"""macrodiff-flow: macro placement flow."""
