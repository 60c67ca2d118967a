"""Code as policies: the model writes a short program against a small API; a sandbox runs it (ours, beside NLaP)."""
