# Makefile of the generated controller maglev_mpc_offset_free (mpcgen 0.1.0).
#   make          builds libmaglev_mpc_offset_free.a and the demo example/maglev_mpc_offset_free_demo
#   make run      runs the demo (closed loop on the linear model)
CC ?= cc
CFLAGS ?= -std=c99 -O2 -Wall -Wextra -Wpedantic -Werror -Wconversion -Wshadow -Wfloat-equal
CPPFLAGS += -Iinclude -Isrc
AR ?= ar

SRC = src/maglev_mpc_offset_free.c src/maglev_mpc_offset_free_data.c src/mpcgen_qp.c
OBJ = $(SRC:.c=.o)

all: libmaglev_mpc_offset_free.a example/maglev_mpc_offset_free_demo

libmaglev_mpc_offset_free.a: $(OBJ)
	$(AR) rcs $@ $(OBJ)

example/maglev_mpc_offset_free_demo: example/main.c libmaglev_mpc_offset_free.a
	$(CC) $(CPPFLAGS) $(CFLAGS) -o $@ example/main.c libmaglev_mpc_offset_free.a -lm

run: example/maglev_mpc_offset_free_demo
	./example/maglev_mpc_offset_free_demo

clean:
	rm -f $(OBJ) libmaglev_mpc_offset_free.a example/maglev_mpc_offset_free_demo

.PHONY: all run clean
