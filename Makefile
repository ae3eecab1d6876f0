# hpvkit: the two commands of the README, and a few conveniences.
#   make demo   install deps, build, render the embedded default scene and the CT head
#   make test   install deps, build, run the test suite
#   make test-cluster  Makefile.jobs on a real single-node Slurm and SGE (root; scripts/cluster/test-cluster)
BUILD   ?= build
JOBS    ?= $(shell nproc)
DATA    ?= $(abspath ../shared/data)
CMAKE_FLAGS ?=

.PHONY: all deps configure build test test-cluster demo bench clean
all: build

deps:
	@scripts/install-deps

configure: deps
	cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release -DHPV_DATA_DIR=$(DATA) $(CMAKE_FLAGS)

build: configure
	cmake --build $(BUILD) -j$(JOBS)

test: build
	cd $(BUILD) && ctest --output-on-failure -j$(JOBS) --timeout 900

test-cluster: build
	BUILD=$(BUILD) scripts/cluster/test-cluster

demo: build
	@BUILD=$(BUILD) DATA=$(DATA) scripts/demo

bench: build
	/usr/bin/python3 bench/render_bench.py --build $(BUILD) --data $(DATA)

clean:
	rm -rf $(BUILD)
