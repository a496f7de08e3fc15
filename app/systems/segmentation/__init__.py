"""Semantic segmentation of underwater imagery (Islam 2021, Ch. 8 'SUIM'): SUIM-Net RSB / VGG."""
