# The front door: `make demo` runs the HIL demo, `make test` runs every test.
.PHONY: demo test unit bench lint setup mutation named-mutants

setup:
	scripts/bootstrap

demo:
	scripts/demo

test:
	scripts/test

unit: setup
	.venv/bin/python -m pytest -m "not hil"

bench: setup
	scripts/bench

lint: setup
	.venv/bin/ruff check .

# A report, not a test (hours for every module): mutants of daemon/core, dbc and
# offline/metrics.py that the fast tests kill; reports/mutation/summary.txt. Runs nice'd.
mutation: setup
	test -x .venv/bin/mutmut || .venv/bin/python -m pip install -q -e '.[mutation]'
	nice -n 15 scripts/mutation $(MODULES)

# The eight wrong implementations issue 13 named (signs, a swapped weight pair, a dropped lag or
# bound), each applied alone to a copy of the tree: do the fast core tests fail? (~2 min)
named-mutants: setup
	.venv/bin/python scripts/named_mutants.py
