"""ISPD2005 designs: the MMS conversion (`mms`) the flow places them in."""
