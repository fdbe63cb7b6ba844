# The commands of the guide workspace: `make demo`, `make test` and `make reproduce`.
# Each runs the idempotent set-up first, so a fresh clone needs nothing else.
SHELL := /bin/bash
ENV := source scripts/env.sh

.PHONY: setup demo test lint unit bench mutation reproduce ablations adaptation person-check paper-estimate soak clean

setup:
	@bash scripts/setup.sh

demo: setup
	@$(ENV) && bash scripts/demo.sh

# The demo's method over data seeds x CMA-ES seeds on fresh confirmation participants, then
# the merge into docs/results/reproduce.md (scripts/reproduce.py; not part of `make demo`).
# REPRO_DATA_SEEDS / REPRO_CMA_SEEDS (3 x 3), the demo's DEMO_* sizes, REPRO_ARGS='--jobs 2'.
reproduce: setup
	@$(ENV) && python scripts/reproduce.py $(REPRO_ARGS)

# Why G + H is not smoother here: the cells of guide_eval.ablations over 5 CMA-ES seeds each,
# a reduced user test on the development population; writes docs/results/ablations.md
# (scripts/ablations.py; after `make demo`, whose HPPN it reuses). ABLATION_ARGS='--cell sparc_100'.
ablations: setup
	@$(ENV) && python scripts/ablations.py $(ABLATION_ARGS)

# Generic against personalised guidance on new people (#26): calibration, adapt_hppn,
# adapt_policy and the user test per person, two draws; writes docs/results/adaptation.md
# (scripts/adaptation.py; after `make demo`, whose models it starts from). ADAPTATION_ARGS.
adaptation: setup
	@$(ENV) && python scripts/adaptation.py $(ADAPTATION_ARGS)

# The controller's person check (#26 item 1) on the same new people: the user test of the
# demo's generic guides with it and without it, two draws; writes docs/results/person_check.md
# (scripts/person_check.py; after `make demo`). PERSON_CHECK_ARGS='--draw development'.
person-check: setup
	@$(ENV) && python scripts/person_check.py $(PERSON_CHECK_ARGS)

# Two pytest-xdist workers (pinned), one test file each at a time, the longest first
# (tests/conftest.py SLOW_FIRST). test_hppn_node's malformed-depth test, which timed out under
# two workers in 2 of 4 runs, sends only small malformed images now (see bad_images).
test: setup lint
	@$(ENV) && python -m pytest -q -n 2 --dist loadfile

# DEMO_SCALE=paper projected from each stage's rate measured at two small sizes (#24 item 4;
# a few minutes, after `make demo`, whose models the user test runs); writes
# docs/results/paper.md (scripts/paper_scale.py). PAPER_ARGS='--keep --work /tmp/ps'.
paper-estimate: setup
	@$(ENV) && python scripts/paper_scale.py $(PAPER_ARGS)

lint: setup
	@$(ENV) && ruff check .

bench: setup
	@$(ENV) && for b in bench/bench_*.py; do python $$b || exit 1; done

# The live session with injected faults, 20 minutes; writes docs/results/soak.md (SOAK_ARGS: more).
soak: setup
	@$(ENV) && python scripts/soak.py --minutes 20 $(SOAK_ARGS)

# Mutation testing of the safety-critical and numerical cores (not part of `make test`):
# mutmut, pinned in requirements-mutation.txt, goes into .venv; mutation.toml lists the modules,
# their unit tests and the equivalent mutants. MUTATION_ARGS='protocol safety' runs a few.
mutation: setup
	@$(ENV) && pip install --quiet --disable-pip-version-check -r requirements-mutation.txt \
		-c constraints.txt && python scripts/mutation.py $(MUTATION_ARGS)

clean:
	rm -rf build install log
