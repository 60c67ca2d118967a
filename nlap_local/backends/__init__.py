"""LLM backends, the model catalog and model fetching."""
