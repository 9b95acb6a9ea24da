"""The fuzz campaign (`benchmarks/fuzz_decoders.py`), one module per family of decoders."""
