# matdem.h - build the tests, examples and tools.  `make test`, `make demo`.
CC      ?= cc
CXX     ?= c++
OPT     ?= -O2
WARN    = -Wall -Wextra -Wpedantic
CFLAGS  ?= $(OPT) -std=c99 $(WARN)
OMP     ?= -fopenmp
LDLIBS  = -lm
# tools (benchmarks) are built for speed; the speed figures need these flags
# (sqrt without errno inlines; the library is correct without them)
TOOLOPT ?= -O3 -march=native -fno-math-errno -fno-trapping-math
B       = build

EXAMPLES = $(patsubst examples/%.c,$(B)/%,$(wildcard examples/*.c))
TOOLS    = $(patsubst tools/%.c,$(B)/%,$(wildcard tools/*.c))

.PHONY: all test demo bench examples tools clean check-compile
all: $(B)/test_matdem $(EXAMPLES) $(TOOLS)

$(B):
	mkdir -p $(B)

$(B)/test_matdem: tests/test_matdem.c $(wildcard tests/t_*.c) matdem.h | $(B)
	$(CC) $(CFLAGS) $(OMP) -I. $< -o $@ $(LDLIBS)

$(B)/%: examples/%.c matdem.h | $(B)
	$(CC) $(CFLAGS) $(OMP) -I. $< -o $@ $(LDLIBS)

$(B)/%: tools/%.c matdem.h | $(B)
	$(CC) $(CFLAGS) $(TOOLOPT) $(OMP) -I. $< -o $@ $(LDLIBS)

test: $(B)/test_matdem
	./$(B)/test_matdem

demo: $(B)/demo
	./$(B)/demo

examples: $(EXAMPLES)
tools: $(TOOLS)

# block scene against LAMMPS on the same machine, in one script
bench: $(B)/bench
	./tools/bench_vs_lammps.sh

# the header alone as C99, C++ and with OpenMP, no warnings allowed
check-compile: | $(B)
	printf '#define MATDEM_IMPLEMENTATION\n#include "matdem.h"\nint main(void){return 0;}\n' > $(B)/cc.c
	cp $(B)/cc.c $(B)/cc.cc
	$(CC) -std=c99 $(WARN) -Werror -I. -c $(B)/cc.c -o $(B)/cc1.o
	$(CC) -std=c99 $(WARN) -Werror -fopenmp -I. -c $(B)/cc.c -o $(B)/cc2.o
	$(CXX) -std=c++11 $(WARN) -Werror -I. -c $(B)/cc.cc -o $(B)/cc3.o
	$(CXX) -std=c++11 $(WARN) -Werror -fopenmp -I. -c $(B)/cc.cc -o $(B)/cc4.o
	clang -std=c99 $(WARN) -Werror -I. -c $(B)/cc.c -o $(B)/cc5.o

clean:
	rm -rf $(B) out
