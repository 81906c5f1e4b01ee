# The front door: `make demo` runs the HIL demo, `make test` runs every test.
.PHONY: demo test unit bench lint setup mutation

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
