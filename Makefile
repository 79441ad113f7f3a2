# Everything viper needs is installed here, into .venv, by `make`, at the exact versions
# (and hashes) of requirements.lock. `make lock` refreshes the lock from pyproject.toml.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
NODESET := $(VENV)/share/viper/nodesets/Opc.Ua.MachineVision.NodeSet2.xml

.PHONY: all setup demo test lint bench lock clean chromium aravis

all: demo

$(STAMP): requirements.lock pyproject.toml | aravis
	rm -rf *.egg-info   # a stale one in the work tree would shadow the installed entry points
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --require-hashes --no-deps -r requirements.lock
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	$(PY) -m pip check
	touch $(STAMP)

setup: $(STAMP) $(NODESET)

# OPC 40100-1's published NodeSet (OPC UA for Machine Vision, OPC Foundation MIT licence), which the
# station's OPC UA server imports (controller/opcua/machine_vision.py): taken from the npm registry's
# node-opcua-nodesets package, pinned by version and sha256, into the venv.
NODESET_PKG := node-opcua-nodesets-2.187.4.tgz
NODESET_URL := https://registry.npmjs.org/node-opcua-nodesets/-/$(NODESET_PKG)
NODESET_SHA := ae7ae0de57d1893f14f7661300b244f5eab0fa94f5ce87cc02b17f014681c04f
NODESET_XML_SHA := 3e67454155a9618e0981aa8b3ee248f7a9ee216f9f915b53eb26a69533c0cc62
$(NODESET): | $(STAMP)
	mkdir -p $(@D)
	$(PY) -c "import sys, urllib.request; urllib.request.urlretrieve(sys.argv[1], sys.argv[2])" \
	  $(NODESET_URL) $(@D)/$(NODESET_PKG)
	echo "$(NODESET_SHA)  $(@D)/$(NODESET_PKG)" | sha256sum -c --quiet
	tar -xzf $(@D)/$(NODESET_PKG) -C $(@D) --strip-components=2 package/nodesets/$(@F)
	echo "$(NODESET_XML_SHA)  $@" | sha256sum -c --quiet
	rm $(@D)/$(NODESET_PKG)

# The main job on the simulated cell: plan the stepped block, run 5 parts, print the summary.
demo: $(STAMP) $(NODESET)
	$(VENV)/bin/viper run config/recipes/stepped_block.yaml --parts 5 --db results/viper.db

# The whole suite (what .ci/run calls): lint (ruff + mypy), then every test, on one pytest-xdist
# worker per core (tests/conftest.py keeps the GigE camera tests on one worker).
test: $(STAMP) $(NODESET) lint chromium
	$(PY) -m pytest -n auto --dist loadgroup

# Debian's chromium for the HMI's browser tests (tests/system/test_hmi_browser.py drives it with
# playwright): installed when missing (needs root, as CI runs), nothing to do when present.
chromium:
	@command -v chromium >/dev/null || (apt-get update && DEBIAN_FRONTEND=noninteractive \
	  apt-get install -y --no-install-recommends chromium)

# Debian's Aravis (the GenICam / GigE Vision stack of the genicam camera backend and its emulator,
# drivers/genicam_camera.py, sim/gige_camera.py) and what pip needs to build PyGObject and pycairo
# from their sdists (requirements.lock): installed when missing (needs root), else nothing to do.
ARAVIS_DEBS := gir1.2-aravis-0.8 libgirepository1.0-dev libcairo2-dev pkg-config gcc
aravis:
	@dpkg-query -W -f='$${Status}\n' $(ARAVIS_DEBS) 2>/dev/null | grep -c '^install ok installed' \
	  | grep -qx $(words $(ARAVIS_DEBS)) || (apt-get update && DEBIAN_FRONTEND=noninteractive \
	  apt-get install -y --no-install-recommends $(ARAVIS_DEBS))

# ruff, then mypy on the packages ([tool.mypy] in pyproject.toml: strict on common/ and most
# of planner/, every module checked; its type-check debt list may only shrink, empty today)
lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/mypy


bench: $(STAMP)
	for b in benchmarks/*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

# Re-resolve every dependency (newest versions pyproject.toml allows, Python 3.11, x86_64
# Linux) into requirements.lock, with hashes. uv only resolves here; pip installs.
lock: $(STAMP)
	$(PY) -m pip install --quiet uv==0.13.15
	$(VENV)/bin/uv pip compile pyproject.toml requirements/build.in --extra test \
	  --python-version 3.11 --python-platform x86_64-unknown-linux-gnu \
	  --generate-hashes --no-header -o requirements.lock

clean:
	rm -rf $(VENV) build *.egg-info
