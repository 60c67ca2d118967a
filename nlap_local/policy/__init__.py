"""The NLaP planner: prompts, action-plan schema, parsing, coordinate mapping."""
