# charanim's tasks, for humans and CI alike. `make help` lists them.
PY ?= python3
PIP ?= $(PY) -m pip

.DEFAULT_GOAL := help
.PHONY: help system-deps install dev lint fmt test test-rust test-py bench bench-rust bench-py bench-fuzz stubtest

help: ## list the targets
	@grep -E '^[a-zA-Z_-]+:.*?## ' $(MAKEFILE_LIST) | awk 'BEGIN {FS = ":.*?## "}; {printf "  %-12s %s\n", $$1, $$2}'

# Chromium only recommends a font (fonts-liberation), which --no-install-recommends leaves out:
# a fresh machine then has none, and the editor's page would be laid out without text.
SYSTEM_PACKAGES := mesa-vulkan-drivers libvulkan1 chromium fonts-dejavu-core

system-deps: ## Mesa's software Vulkan (lavapipe) so the wgpu renderer runs without a GPU, and Chromium and a font for the editor's browser tests (Debian, root)
	@if dpkg -s $(SYSTEM_PACKAGES) >/dev/null 2>&1; then :; \
	elif command -v apt-get >/dev/null && [ "$$(id -u)" = 0 ]; then \
		echo "installing $(SYSTEM_PACKAGES)"; \
		apt-get update -qq && apt-get install -y -qq --no-install-recommends $(SYSTEM_PACKAGES) >/dev/null; \
	else \
		echo "system-deps: cannot install $(SYSTEM_PACKAGES) (needs Debian's apt-get as root); the browser tests skip without Chromium, and fail with CI set"; \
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

bench-fuzz: ## fuzz the BVH and joints readers at length (CHARANIM_FUZZ_PROFILE=large)
	$(PY) benches/run.py fuzz

bench: bench-rust bench-py ## every benchmark
