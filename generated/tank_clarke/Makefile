# Makefile of the generated controller tank_clarke (mpcgen 0.1.0).
#   make          builds libtank_clarke.a and the demo example/tank_clarke_demo
#   make run      runs the demo (closed loop on the linear model)
CC ?= cc
CFLAGS ?= -std=c99 -O2 -Wall -Wextra -Wpedantic -Werror -Wconversion -Wshadow -Wfloat-equal
CPPFLAGS += -Iinclude -Isrc
AR ?= ar

SRC = src/tank_clarke.c src/tank_clarke_data.c
OBJ = $(SRC:.c=.o)

all: libtank_clarke.a example/tank_clarke_demo

libtank_clarke.a: $(OBJ)
	$(AR) rcs $@ $(OBJ)

example/tank_clarke_demo: example/main.c libtank_clarke.a
	$(CC) $(CPPFLAGS) $(CFLAGS) -o $@ example/main.c libtank_clarke.a

run: example/tank_clarke_demo
	./example/tank_clarke_demo

clean:
	rm -f $(OBJ) libtank_clarke.a example/tank_clarke_demo

.PHONY: all run clean
