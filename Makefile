# The two commands a newcomer needs: `make run` and `make test`. Both fetch the native inputs
# (MuJoCo 3.17.0 and the Adroit model, pinned by sha256) into .deps/ on first use.

SHARED ?= ../shared
POLICY ?= $(SHARED)/data/policies/dapg-relocate-v0-policy.json
CARGO  ?= cargo

.PHONY: run test deps build check bench clean-deps

deps:
	@scripts/deps.sh

build: deps
	$(CARGO) build --release --workspace

# Until the capture daemon lands, `make run` shows the most useful thing the binary does: the DAPG
# expert policy evaluated in the paper's full initial-state space, with a live progress bar.
run: build
	@if [ ! -f "$(POLICY)" ]; then echo "make run: no policy at $(POLICY) (set POLICY=...)" >&2; exit 1; fi
	./target/release/dexrec eval --policy "$(POLICY)" --space full --episodes 200

test: deps
	$(CARGO) test --workspace

check: deps
	$(CARGO) fmt --all --check
	$(CARGO) clippy --workspace --all-targets -- -D warnings

bench: build
	./target/release/dexrec bench

clean-deps:
	rm -rf .deps
