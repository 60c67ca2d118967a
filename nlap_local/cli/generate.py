"""`nlap generate`: one prompt through any backend, optionally under a JSON Schema, for a quick check."""

from __future__ import annotations

import json
from pathlib import Path

import click

from nlap_local.cli.output import emit_json, json_option
from nlap_local.core.errors import ConfigError
from nlap_local.core.progress import note


@click.command()
@click.argument("prompt")
@click.option("--model", "model_id", default=None, help="Catalog model id (default: the kit's default model), or a reference: a .gguf file, a Hugging Face folder, openai:http://HOST:PORT/v1#NAME, ollama/NAME or llama-server[:PORT]/NAME.")
@click.option("--backend", default=None, help="llama_cpp, transformers or openai_http (default: the model's first).")
@click.option("--schema", "schema_file", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="A JSON Schema file the reply must satisfy (grammar-constrained).")
@click.option("--reasoning", is_flag=True, help="Allow free text before the JSON, ended by --delimiter.")
@click.option("--delimiter", default="```json\n", show_default=True, help="Ends the free reasoning text.")
@click.option("--reasoning-chars", default=1200, show_default=True, help="Most characters of reasoning.")
@click.option("--system", default=None, help="A system prompt.")
@click.option("--max-tokens", default=512, show_default=True, help="Most tokens to generate.")
@click.option("--temperature", default=0.0, show_default=True, help="0 is greedy (deterministic).")
@click.option("--seed", default=0, show_default=True, help="Sampling seed (temperature > 0).")
@click.option("--base-url", default=None, help="openai_http: server URL (else NLAP_OPENAI_BASE_URL).")
@click.option("--dialect", default=None, help="openai_http: json_schema, json_object, gbnf or none.")
@json_option
def generate(prompt: str, model_id: str | None, backend: str | None, schema_file: Path | None, reasoning: bool,
             delimiter: str, reasoning_chars: int, system: str | None, max_tokens: int, temperature: float,
             seed: int, base_url: str | None, dialect: str | None, as_json: bool) -> None:
    """Generate a reply to PROMPT. The text goes to stdout, token counts and speeds to stderr."""
    from nlap_local.backends import (
        GenerationRequest,
        OutputConstraint,
        ReasoningPrefix,
        Sampling,
        load_backend,
    )

    constraint = None
    if schema_file is not None:
        try:
            schema = json.loads(schema_file.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise ConfigError(f"{schema_file} is not JSON: {exc}.") from exc
        prefix = ReasoningPrefix(delimiter.encode().decode("unicode_escape"), reasoning_chars) if reasoning else None
        constraint = OutputConstraint.from_schema(schema, reasoning=prefix, name=schema_file.stem)
    http = None
    if base_url or dialect:
        from nlap_local.backends.openai_http import HttpConfig

        http = HttpConfig.from_env(model_id, base_url=base_url, dialect=dialect)
        backend = backend or "openai_http"
    sampling = Sampling(temperature=temperature, max_tokens=max_tokens, seed=seed)
    engine = load_backend(model_id, backend, http=http)
    try:
        completion = engine.generate(GenerationRequest.chat(prompt, system, constraint, sampling))
    finally:
        engine.close()
    if as_json:
        emit_json(completion.to_dict())
        return
    click.echo(completion.text)
    note(f"{completion.backend} {completion.model}: {completion.prompt_tokens} prompt tokens "
         f"({completion.prefill_tokens_per_second:.1f} tok/s), {completion.completion_tokens} generated "
         f"({completion.decode_tokens_per_second:.1f} tok/s), finish: {completion.finish_reason}")
    if completion.validation_error:
        note(f"not valid under the schema: {completion.validation_error}")
