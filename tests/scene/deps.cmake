set(SWEEPMAP_STAGE_TEST_DEPS assimp::assimp)
