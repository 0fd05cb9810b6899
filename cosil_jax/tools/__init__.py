"""Tools around the loop: run records, resume, comparisons, grids, renders, launching over
devices, hosts and one process per core."""
