"""Training recipe of the `ddd` deep diver detector (Ch. 2): data generation, model, training, export.

Never imported at runtime by `app/`.
"""
