# denoise: see ../shared/DESIGN.md
