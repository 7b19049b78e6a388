# The two commands a newcomer needs: `make run` and `make test`. Both fetch the native inputs
# (MuJoCo 3.17.0 and the Adroit model, pinned by sha256) into .deps/ on first use.

CARGO  ?= cargo

.PHONY: run test deps web build check bench fixture eval clean-deps

deps:
	@scripts/deps.sh

# The control page's npm packages, pinned in web/package-lock.json: three.js (served with the page)
# and, for `make check`, eslint. Installed again when either is missing.
web:
	@if [ -f web/package-lock.json ] && { [ ! -d web/node_modules/three ] || [ ! -x web/node_modules/.bin/eslint ]; }; then \
		command -v npm >/dev/null || { echo "make: npm is needed once for the control page (apt-get install npm)" >&2; exit 1; }; \
		cd web && npm ci --no-audit --no-fund; fi

build: deps
	$(CARGO) build --release --workspace

# The capture daemon on its embedded default: the bundled fixture recording replayed in a loop,
# the store in ./data, the page on localhost. It prints the page URL with its token.
run: build web
	./target/release/dexrec serve --data data --listen $(or $(LISTEN),127.0.0.1:8080)

# A policy in the paper's full space, with a live progress bar: the bundled DAPG expert, or
# POLICY=FILE (a dapg-gaussian-mlp-v1 JSON, e.g. runs/r1/policy.json).
eval: build
	./target/release/dexrec eval $(if $(POLICY),--policy "$(POLICY)") --space full --episodes 200

# Regenerates the bundled fixture recording.
fixture: build
	./target/release/dexrec fixture -o recordings/fixtures/scripted-relocate.mcap

test: deps web
	@scripts/browser.sh
	@scripts/nats.sh
	@scripts/pyenv.sh
	$(CARGO) test --workspace

check: deps web
	$(CARGO) fmt --all --check
	$(CARGO) clippy --workspace --all-targets -- -D warnings
	cd web && npm run --silent lint

bench: build
	./target/release/dexrec bench

clean-deps:
	rm -rf .deps
