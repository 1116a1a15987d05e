"""Private helpers with no paper content: argument validation, atomic files, row
reductions, stderr capture, scalar root finding."""
