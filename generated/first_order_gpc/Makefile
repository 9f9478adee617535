# Makefile of the generated controller first_order_gpc (mpcgen 0.1.0).
#   make          builds libfirst_order_gpc.a and the demo example/first_order_gpc_demo
#   make run      runs the demo (closed loop on the linear model)
CC ?= cc
CFLAGS ?= -std=c99 -O2 -Wall -Wextra -Wpedantic -Werror -Wconversion -Wshadow -Wfloat-equal
CPPFLAGS += -Iinclude -Isrc
AR ?= ar

SRC = src/first_order_gpc.c src/first_order_gpc_data.c
OBJ = $(SRC:.c=.o)

all: libfirst_order_gpc.a example/first_order_gpc_demo

libfirst_order_gpc.a: $(OBJ)
	$(AR) rcs $@ $(OBJ)

example/first_order_gpc_demo: example/main.c libfirst_order_gpc.a
	$(CC) $(CPPFLAGS) $(CFLAGS) -o $@ example/main.c libfirst_order_gpc.a

run: example/first_order_gpc_demo
	./example/first_order_gpc_demo

clean:
	rm -f $(OBJ) libfirst_order_gpc.a example/first_order_gpc_demo

.PHONY: all run clean
