# Convenience targets; the README's commands are the reference.
BENCH ?= ../shared/benchmarks

.PHONY: install test lint demo bench
install:
	python3 -m pip install -e '.[test]'
test:
	FLOW_BENCHMARKS=$(BENCH) python3 -m pytest -q tests
lint:
	ruff check flow macrodiff tests benchmarks
demo:
	flow demo --out runs/demo
bench:
	FLOW_BENCHMARKS=$(BENCH) flow bench --work runs/bench
