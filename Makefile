# Quick start: `make demo` and `make test` (both install what is missing first).
BUILD      ?= build
BUILD_TYPE ?= Release
JOBS       ?= 2
CMAKE_ARGS ?=

# Build and test dependencies, all from Debian.
DEB_PACKAGES = cmake g++ make pkg-config libcli11-dev libopenimageio-dev nlohmann-json3-dev zlib1g-dev libdeflate-dev \
               libgdcm-dev libgtest-dev libgmock-dev googletest libbenchmark-dev \
               openimageio-tools python3 python3-nibabel python3-numpy python3-openimageio gnuplot-nox imagemagick fonts-dejavu-core \
               ffmpeg parallel python3-pydicom python3-gdcm teem-apps jq
FUZZ_PACKAGES = clang libclang-rt-14-dev

.PHONY: all deps build test demo bench sanitize fuzz clean

all: build

deps:
	@scripts/install-deps.sh $(DEB_PACKAGES)

# Keyed on the generated Makefile, not on CMakeCache.txt: a configure that failed (`make build` before the
# dependencies were installed) leaves a cache behind but no Makefile, and must run again.
$(BUILD)/Makefile:
	cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=$(BUILD_TYPE) $(CMAKE_ARGS)

build: $(BUILD)/Makefile
	cmake --build $(BUILD) -j $(JOBS)

test: deps
	$(MAKE) build
	ctest --test-dir $(BUILD) --output-on-failure -j $(JOBS)

demo: deps
	$(MAKE) build
	scripts/flythrough.sh --demo --build $(BUILD) --output out/demo

bench: deps
	$(MAKE) build
	$(BUILD)/bin/ve_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only=true

# The whole test suite under AddressSanitizer and UndefinedBehaviorSanitizer, in its own build tree.
sanitize: deps
	cmake -S . -B build-sanitize -DCMAKE_BUILD_TYPE=RelWithDebInfo -DVE_SANITIZE=ON -DVE_BENCHMARKS=OFF
	cmake --build build-sanitize -j $(JOBS)
	ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 LSAN_OPTIONS=suppressions=$(CURDIR)/scripts/lsan-suppressions.txt:print_suppressions=0 \
	  ctest --test-dir build-sanitize --output-on-failure -j $(JOBS)

FUZZ_SECONDS ?= 60
fuzz: deps
	@scripts/install-deps.sh $(FUZZ_PACKAGES)
	CXX=clang++ cmake -S . -B build-fuzz -DCMAKE_BUILD_TYPE=RelWithDebInfo -DVE_FUZZ=ON -DVE_BENCHMARKS=OFF
	cmake --build build-fuzz -j $(JOBS)
	scripts/run-fuzzers.sh build-fuzz/fuzz testdata/fuzz $(FUZZ_SECONDS)

clean:
	rm -rf $(BUILD) build-sanitize build-fuzz
