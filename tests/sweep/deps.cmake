# The CLI test parses sweeps.json.
set(SWEEPMAP_STAGE_TEST_DEPS nlohmann_json::nlohmann_json)
