# Makefile of the generated controller maglev_pd_random (mpcgen 0.1.0).
#   make          builds libmaglev_pd_random.a and the demo example/maglev_pd_random_demo
#   make run      runs the demo (closed loop on the linear model)
CC ?= cc
CFLAGS ?= -std=c99 -O2 -Wall -Wextra -Wpedantic -Werror -Wconversion -Wshadow -Wfloat-equal
CPPFLAGS += -Iinclude -Isrc
AR ?= ar

SRC = src/maglev_pd_random.c src/maglev_pd_random_data.c
OBJ = $(SRC:.c=.o)

all: libmaglev_pd_random.a example/maglev_pd_random_demo

libmaglev_pd_random.a: $(OBJ)
	$(AR) rcs $@ $(OBJ)

example/maglev_pd_random_demo: example/main.c libmaglev_pd_random.a
	$(CC) $(CPPFLAGS) $(CFLAGS) -o $@ example/main.c libmaglev_pd_random.a

run: example/maglev_pd_random_demo
	./example/maglev_pd_random_demo

clean:
	rm -f $(OBJ) libmaglev_pd_random.a example/maglev_pd_random_demo

.PHONY: all run clean
