# Sensor scheduling (seed 001): `make schedule-demo` solves the AUV example of section II and
# plots it; `make schedule-bench` runs benchmarks/schedule_search.py.
.PHONY: schedule-demo schedule-bench schedule-doc-plot

schedule-demo:
	@mkdir -p $(BUILD)
	$(PY) -m tvlqg schedule examples/auv_surfacing.toml --json $(BUILD)/auv_surfacing.json --plot $(BUILD)/auv_surfacing.png

schedule-doc-plot:
	$(PY) -m tvlqg schedule examples/auv_surfacing.toml --quiet --plot docs/img/auv_surfacing.png

schedule-bench:
	$(PY) benchmarks/schedule_search.py

DEMO_TARGETS += schedule-demo
