# charanim's tasks, for humans and CI alike. `make help` lists them.
PY ?= python3
PIP ?= $(PY) -m pip

.DEFAULT_GOAL := help
.PHONY: help system-deps install dev lint fmt test test-rust test-py bench bench-rust bench-py stubtest

help: ## list the targets
	@grep -E '^[a-zA-Z_-]+:.*?## ' $(MAKEFILE_LIST) | awk 'BEGIN {FS = ":.*?## "}; {printf "  %-12s %s\n", $$1, $$2}'

system-deps: ## Mesa's software Vulkan (lavapipe) so the wgpu renderer runs without a GPU, and Chromium for the editor's browser tests (Debian, root)
	@if command -v apt-get >/dev/null && [ "$$(id -u)" = 0 ] && ! dpkg -s mesa-vulkan-drivers libvulkan1 chromium >/dev/null 2>&1; then \
		echo "installing mesa-vulkan-drivers libvulkan1 chromium"; \
		apt-get update -qq && apt-get install -y -qq --no-install-recommends mesa-vulkan-drivers libvulkan1 chromium >/dev/null; \
	fi

install: ## build and install charanim (Rust extension included) with its test tools and Ray
	$(PIP) install --quiet --upgrade pip
	$(PIP) install --quiet -e ".[test,ray]"

lint: ## cargo fmt --check, clippy -D warnings, ruff check and ruff format --check
	cargo fmt --all -- --check
	cargo clippy --workspace --all-targets -- -D warnings
	$(PY) -m ruff check python tests benches
	$(PY) -m ruff format --check python tests benches

fmt: ## format Rust and Python sources in place
	cargo fmt --all
	$(PY) -m ruff format python tests benches
	$(PY) -m ruff check --fix python tests benches

test-rust: ## cargo test for the Rust crates
	cargo test --workspace

test-py: ## pytest
	$(PY) -m pytest

stubtest: ## check that _core.pyi matches the compiled module
	$(PY) -m mypy.stubtest charanim._core

test: system-deps install lint test-rust test-py stubtest ## install, lint and run every test (what CI runs)

bench-rust: ## criterion benchmarks of the Rust core
	cargo bench --workspace

bench-py: ## Python benchmarks (benches/)
	$(PY) benches/run.py

bench: bench-rust bench-py ## every benchmark
