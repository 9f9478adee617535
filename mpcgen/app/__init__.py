"""The application layer: problem files, simulation, studies, reproduction of the papers."""
