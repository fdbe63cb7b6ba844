# The two commands of the guide workspace: `make demo` and `make test`.
# Each runs the idempotent set-up first, so a fresh clone needs nothing else.
SHELL := /bin/bash
ENV := source scripts/env.sh

.PHONY: setup demo test lint unit bench clean

setup:
	@bash scripts/setup.sh

demo: setup
	@$(ENV) && bash scripts/demo.sh

test: setup lint
	@$(ENV) && python -m pytest -q

lint: setup
	@$(ENV) && ruff check .

bench: setup
	@$(ENV) && for b in bench/bench_*.py; do python $$b || exit 1; done

clean:
	rm -rf build install log
