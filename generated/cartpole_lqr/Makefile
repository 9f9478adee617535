# Makefile of the generated controller cartpole_lqr (mpcgen 0.1.0).
#   make          builds libcartpole_lqr.a and the demo example/cartpole_lqr_demo
#   make run      runs the demo (closed loop on the linear model)
CC ?= cc
CFLAGS ?= -std=c99 -O2 -Wall -Wextra -Wpedantic -Werror -Wconversion -Wshadow -Wfloat-equal
CPPFLAGS += -Iinclude -Isrc
AR ?= ar

SRC = src/cartpole_lqr.c src/cartpole_lqr_data.c
OBJ = $(SRC:.c=.o)

all: libcartpole_lqr.a example/cartpole_lqr_demo

libcartpole_lqr.a: $(OBJ)
	$(AR) rcs $@ $(OBJ)

example/cartpole_lqr_demo: example/main.c libcartpole_lqr.a
	$(CC) $(CPPFLAGS) $(CFLAGS) -o $@ example/main.c libcartpole_lqr.a

run: example/cartpole_lqr_demo
	./example/cartpole_lqr_demo

clean:
	rm -f $(OBJ) libcartpole_lqr.a example/cartpole_lqr_demo

.PHONY: all run clean
