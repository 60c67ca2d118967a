"""The 17 VIMA-Bench tasks: episode specs, prompts, oracles and success checks."""
