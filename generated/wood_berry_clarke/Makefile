# Makefile of the generated controller wood_berry_clarke (mpcgen 0.1.0).
#   make          builds libwood_berry_clarke.a and the demo example/wood_berry_clarke_demo
#   make run      runs the demo (closed loop on the linear model)
CC ?= cc
CFLAGS ?= -std=c99 -O2 -Wall -Wextra -Wpedantic -Werror -Wconversion -Wshadow -Wfloat-equal
CPPFLAGS += -Iinclude -Isrc
AR ?= ar

SRC = src/wood_berry_clarke.c src/wood_berry_clarke_data.c
OBJ = $(SRC:.c=.o)

all: libwood_berry_clarke.a example/wood_berry_clarke_demo

libwood_berry_clarke.a: $(OBJ)
	$(AR) rcs $@ $(OBJ)

example/wood_berry_clarke_demo: example/main.c libwood_berry_clarke.a
	$(CC) $(CPPFLAGS) $(CFLAGS) -o $@ example/main.c libwood_berry_clarke.a

run: example/wood_berry_clarke_demo
	./example/wood_berry_clarke_demo

clean:
	rm -f $(OBJ) libwood_berry_clarke.a example/wood_berry_clarke_demo

.PHONY: all run clean
