# Makefile of the generated controller tank_clarke_constrained (mpcgen 0.1.0).
#   make          builds libtank_clarke_constrained.a and the demo example/tank_clarke_constrained_demo
#   make run      runs the demo (closed loop on the linear model)
CC ?= cc
CFLAGS ?= -std=c99 -O2 -Wall -Wextra -Wpedantic -Werror -Wconversion -Wshadow -Wfloat-equal
CPPFLAGS += -Iinclude -Isrc
AR ?= ar

SRC = src/tank_clarke_constrained.c src/tank_clarke_constrained_data.c src/mpcgen_qp.c
OBJ = $(SRC:.c=.o)

all: libtank_clarke_constrained.a example/tank_clarke_constrained_demo

libtank_clarke_constrained.a: $(OBJ)
	$(AR) rcs $@ $(OBJ)

example/tank_clarke_constrained_demo: example/main.c libtank_clarke_constrained.a
	$(CC) $(CPPFLAGS) $(CFLAGS) -o $@ example/main.c libtank_clarke_constrained.a -lm

run: example/tank_clarke_constrained_demo
	./example/tank_clarke_constrained_demo

clean:
	rm -f $(OBJ) libtank_clarke_constrained.a example/tank_clarke_constrained_demo

.PHONY: all run clean
