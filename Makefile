# Every target that needs Python creates the virtual environment first.
VENV   := .venv
PY     := $(VENV)/bin/python
WE     := $(VENV)/bin/waterentry
RUN    ?= data/raw/paper-30deg-0.7MPa
STAMP  := $(VENV)/.installed

.PHONY: setup test validate bench sweep optimize clean

$(STAMP): pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test]'
	touch $(STAMP)

setup: $(STAMP)

test: $(STAMP)
	$(PY) -m pytest -q

validate: $(STAMP)
	$(WE) validate $(RUN)

bench: $(STAMP)
	$(PY) benchmarks/bench.py

sweep: $(STAMP)
	$(WE) sweep --speed 20 --slope 60 --alpha 0,5,-5,10,-10,20,-20 --out reports/studies/alpha
	$(WE) sweep --speed 20 --slope 60 --omega 0,10,-10,30,-30,45,-45 --out reports/studies/omega

optimize: $(STAMP)
	$(WE) optimize --speed 20 --slope 60 --alpha -10,-5,0,5,10 --out reports/studies/optimize

clean:
	rm -rf data/processed reports/*/
