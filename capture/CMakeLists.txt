# capture: see ../shared/DESIGN.md
