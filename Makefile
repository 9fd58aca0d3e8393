# active_mvs: the two commands are `make run` and `make test` (see README.md).
SHELL := /bin/bash
export PATH := /usr/bin:/bin:/usr/sbin:/sbin:$(PATH)

SCENE ?= church
PLANNER ?= circular
DEPTH ?= remode
# RECORD=1: flight.bag in the results directory (scripts/mission --record)
RECORD ?= 0

.PHONY: all deps build test lint bench run clean format format-check

all: build

deps:
	@scripts/setup_deps

build: deps
	@scripts/build

test:
	@scripts/test

lint: build
	@scripts/lint

bench: build
	@scripts/bench all

run: deps
	@case "$(RECORD)" in 0|1|true|false|yes|no|"") ;; \
	  *) echo "make run: RECORD must be 1 (record flight.bag) or 0, got '$(RECORD)'" >&2; exit 2 ;; esac
	@scripts/run_mission --scene $(SCENE) --planner $(PLANNER) --depth $(DEPTH) \
	  $(if $(filter 1 true yes,$(RECORD)),--record)

format:
	@git ls-files '*.h' '*.cpp' | xargs clang-format -i

format-check:
	@git ls-files '*.h' '*.cpp' | xargs clang-format --dry-run --Werror

clean:
	rm -rf .ws .ws.build.log .ws.test.log
