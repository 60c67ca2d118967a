"""The NLaP planner: prompts, action-plan schema, parsing, coordinate mapping, execution (see docs/planner.md).

Entry points: `planner.Planner` / `PlannerConfig` (one LLM call per episode), `rollout.run_episode`
(sample, describe, plan, execute), `execute.execute` (a plan on a built episode, with the failure
taxonomy), `perfect.oracle_plan` (the perfect-text ceiling). Importing this package loads no simulator
and no model runtime.
"""
