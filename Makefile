# The front door: `make demo` runs the HIL demo, `make test` runs every test.
.PHONY: demo test unit bench lint setup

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
