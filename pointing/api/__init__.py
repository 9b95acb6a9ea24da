"""The public Python API's modules; `pointing` (its __init__) exposes their names."""
