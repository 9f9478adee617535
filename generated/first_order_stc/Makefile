# Makefile of the generated controller first_order_stc (mpcgen 0.1.0).
#   make          builds libfirst_order_stc.a and the demo example/first_order_stc_demo
#   make run      runs the demo (closed loop on the linear model)
CC ?= cc
CFLAGS ?= -std=c99 -O2 -Wall -Wextra -Wpedantic -Werror -Wconversion -Wshadow -Wfloat-equal
CPPFLAGS += -Iinclude -Isrc
AR ?= ar

SRC = src/first_order_stc.c src/first_order_stc_data.c
OBJ = $(SRC:.c=.o)

all: libfirst_order_stc.a example/first_order_stc_demo

libfirst_order_stc.a: $(OBJ)
	$(AR) rcs $@ $(OBJ)

example/first_order_stc_demo: example/main.c libfirst_order_stc.a
	$(CC) $(CPPFLAGS) $(CFLAGS) -o $@ example/main.c libfirst_order_stc.a -lm

run: example/first_order_stc_demo
	./example/first_order_stc_demo

clean:
	rm -f $(OBJ) libfirst_order_stc.a example/first_order_stc_demo

.PHONY: all run clean
