# Convenience wrappers around tools/run (which needs only bash and Python >= 3.10).
.PHONY: demo test setup lint
demo:
	tools/run demo
test:
	tools/run test
setup:
	tools/run setup
lint:
	.venv/bin/ruff check .
