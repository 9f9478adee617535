# Makefile of the generated controller msd_lqr (mpcgen 0.1.0).
#   make          builds libmsd_lqr.a and the demo example/msd_lqr_demo
#   make run      runs the demo (closed loop on the linear model)
CC ?= cc
CFLAGS ?= -std=c99 -O2 -Wall -Wextra -Wpedantic -Werror -Wconversion -Wshadow -Wfloat-equal
CPPFLAGS += -Iinclude -Isrc
AR ?= ar

SRC = src/msd_lqr.c src/msd_lqr_data.c
OBJ = $(SRC:.c=.o)

all: libmsd_lqr.a example/msd_lqr_demo

libmsd_lqr.a: $(OBJ)
	$(AR) rcs $@ $(OBJ)

example/msd_lqr_demo: example/main.c libmsd_lqr.a
	$(CC) $(CPPFLAGS) $(CFLAGS) -o $@ example/main.c libmsd_lqr.a

run: example/msd_lqr_demo
	./example/msd_lqr_demo

clean:
	rm -f $(OBJ) libmsd_lqr.a example/msd_lqr_demo

.PHONY: all run clean
