:- module(kb_language,
          [ syntax_table/1,         % -Rows:list(dict)
            program_terms/4,        % +DeclDicts, +InstrDicts, -Decls, -Instrs
            check_program/3,        % +Decls, +Instrs:list(Line-Instr), -Errors:list(dict)
            normal_instruction/3,   % +Run, +Instruction, -Normal
            instruction_text/2,     % +Instruction, -Text:string
            primitive/1,            % +Instruction
            widths_in_range/2,      % +Run, +Instruction
            declaration_word/1,     % ?Word
            slot_type/1             % ?Type
          ]).
:- use_module(library(lists), [member/2, nth1/3, append/2, append/3, reverse/2, sum_list/2,
                                last/2]).
:- use_module(library(apply), [maplist/3, maplist/4, foldl/4, exclude/3]).
:- use_module(world, [with_model/3, normal_place/2, value/2, round4/2, robot_quantity/2,
                        robot_value/3, declared_robot/2]).
:- use_module(settings, [kb_setting/2]).
:- use_module(rules, []).

/** <module> The robot language: its syntax, and checking a program before it runs

Each instruction is declared in the knowledge base with the words it is
written in (kb_rules:instruction/2), so adding an instruction to the
language is adding clauses, not changing a parser:

    instruction(move(Frame), syntax(['MOVE', 'ARM', 'TO', frame(Frame)])).

The Python parser asks syntax_table/1 for these patterns. A parsed program
is checked here: every instruction must have semantics (prec/2 and
post/2, and a robot_command/2 or a compound_action/2 that says how it is
done), every frame it names must be declared, every width must be one the
hand can open to.

    ?- program_terms([], [_{name: "open_hand", args: [0.08], line: 3}], _, Is),
       check_program([], Is, Errors).
    Is = [3-open_hand(0.08)], Errors = [].
*/

%!  declaration_word(?Word) is nondet.
%
%   Word starts a declaration of a program (bridge/knowledge/language.py reads them
%   so): no instruction starts with it.
declaration_word('FRAME').
declaration_word('PART').
declaration_word('FEEDER').
declaration_word('FIXTURE').
declaration_word('LABEL').
declaration_word('ROBOT').

%!  slot_type(?Type) is nondet.
%
%   The slots an instruction's words may have: frame(F), a frame's name,
%   and width(D), a hand opening in metres.
slot_type(frame).
slot_type(width).

%!  syntax_table(-Rows:list(dict)) is det.
%
%   One dict per instruction: `name`, `arity` and `words`, a list whose
%   items are keywords (strings) or slots `_{type: Type, arg: N}` (N the
%   argument of the instruction term the slot fills).
syntax_table(Rows) :-
    findall(_{name: Name, arity: Arity, words: Words},
            ( kb_rules:instruction(I, syntax(Ws)),
              functor(I, Name, Arity),
              I =.. [_|Args],
              maplist(syntax_word(Args), Ws, Words) ),
            Rows).

syntax_word(Args, W, Word) :-
    compound(W), !,
    W =.. [Type, V],
    nth1(N, Args, A), A == V, !,
    Word = _{type: Type, arg: N}.
syntax_word(_, W, S) :-
    atom_string(W, S).

%!  program_terms(+DeclDicts, +InstrDicts, -Decls, -Instrs) is det.
%
%   Turns the parser's dicts into terms: Decls a list of Line-Declaration
%   (see kb_world:declare_world/2), Instrs a list of Line-Instruction.
program_terms(DeclDicts, InstrDicts, Decls, Instrs) :-
    maplist(decl_term, DeclDicts, Decls),
    maplist(instr_term, InstrDicts, Instrs).

decl_term(D, D.line-T) :-
    atom_string(Kind, D.kind),
    decl_term(Kind, D, T).
decl_term(frame, D, frame(Name, Spec)) :-
    atom_string(Name, D.name),
    (   get_dict(relative_to, D, Base0)
    ->  atom_string(Base, Base0),
        [X, Y, Z] = D.offset,
        Spec = relative(Base, xyz(X, Y, Z))
    ;   [X, Y, Z] = D.at,
        Spec = xyz(X, Y, Z)
    ).
decl_term(part, D, part(Name, D.size)) :-
    atom_string(Name, D.name).
decl_term(fixture, D, fixture(Name, xyz(X, Y, Z))) :-
    atom_string(Name, D.name),
    [X, Y, Z] = D.at.
decl_term(robot, D, robot(Quantities)) :-
    dict_pairs(D.quantities, _, Pairs),
    findall(Name = V, ( member(Name-V, Pairs), robot_quantity(Name, _), number(V) ), Quantities).
decl_term(feeder, D, feeder(Name, Part, xyz(X, Y, Z), xyz(DX, DY, DZ), D.count)) :-
    atom_string(Name, D.name),
    atom_string(Part, D.part),
    [X, Y, Z] = D.at,
    [DX, DY, DZ] = D.pitch.

instr_term(D, D.line-T) :-
    atom_string(Name, D.name),
    maplist(arg_term, D.args, Args),
    T =.. [Name|Args].

arg_term(A, A) :- number(A), !.
arg_term(S, A) :- atom_string(A, S).

%!  check_program(+Decls, +Instrs, -Errors:list(dict)) is det.
%
%   Errors (each `_{line: L, message: M}`, for an instruction also `arg`:
%   the argument at fault, 0 for the whole instruction) are what would stop the program
%   from running: declarations that clash or refer to nothing, instructions
%   without semantics, frames not declared, widths out of range.
check_program(Decls, Instrs, Errors) :-
    declared_robot(Decls, Robot),
    b_setval(reprise_robot, Robot),           % what slot_error/4 holds widths against
    exclude(robot_declaration, Decls, Places),
    foldl(check_decl, Places, [] - [], Names - DeclErrors0),
    reverse(DeclErrors0, DeclErrors),
    findall(E, ( member(Line-I, Instrs), instruction_error(I, Names, Line, E) ), InstrErrors),
    findall(E, ( member(Line-D, Decls), reference_error(D, Names, Decls, Line, E) ), RefErrors),
    findall(E, cell_error(Places, E), CellErrors),
    append([DeclErrors, RefErrors, InstrErrors, CellErrors], Errors0),
    sort(line, @=<, Errors0, Errors).

robot_declaration(_-robot(_)).

check_decl(Line-D, Names0 - Errs0, Names - Errs) :-
    arg(1, D, Name),
    functor(D, Kind, _),
    (   memberchk(Name-_, Names0)
    ->  format(string(M), "~w is declared twice", [Name]),
        Names = Names0, Errs = [_{line: Line, message: M}|Errs0]
    ;   Names = [Name-Kind|Names0], Errs = Errs0
    ).

reference_error(frame(Name, relative(Base, _)), Names, Decls, Line, _{line: Line, message: M}) :-
    (   \+ ( memberchk(Base-K, Names), frame_kind(K) )
    ->  format(string(M), "frame ~w is relative to ~w, which is not a declared frame", [Name, Base])
    ;   relative_cycle(Base, Name, Decls, [Base])
    ->  format(string(M), "frame ~w is defined relative to itself (through other frames)", [Name])
    ).
reference_error(feeder(Name, Part, _, _, Count), Names, _, Line, _{line: Line, message: M}) :-
    (   \+ memberchk(Part-part, Names)
    ->  format(string(M), "feeder ~w holds ~w, which is not a declared part", [Name, Part])
    ;   \+ (integer(Count), Count >= 1)
    ->  format(string(M), "feeder ~w must hold at least one part", [Name])
    ;   kb_setting(max_feeder_count, Max), Count > Max
    ->  format(string(M), "feeder ~w holds ~D parts; a feeder holds at most ~D (max_feeder_count)",
               [Name, Count, Max])
    ).
reference_error(part(Name, Size), _, Decls, Line, _{line: Line, message: M}) :-
    declared_robot(Decls, Robot),
    memberchk(max_hand_opening = Max, Robot),
    \+ (number(Size), Size > 0, Size =< Max),
    format(string(M), "part ~w has size ~w; the hand holds parts from 0 to ~w m", [Name, Size, Max]).

% The parts of all feeders together: the physics slows with every part.
cell_error(Decls, _{line: Line, message: M}) :-
    findall(C, ( member(_-feeder(_, _, _, _, C), Decls), integer(C) ), Counts),
    sum_list(Counts, Total),
    kb_setting(max_parts, Max),
    Total > Max,
    last(Decls, Line-_),
    format(string(M), "the feeders hold ~D parts together; the cell holds at most ~D (max_parts)",
           [Total, Max]).

frame_kind(frame).
frame_kind(feeder).
frame_kind(fixture).

% Following the bases of relative frames from Frame leads back to Start.
relative_cycle(Frame, Start, _, _) :-
    Frame == Start, !.
relative_cycle(Frame, Start, Decls, Seen) :-
    memberchk(_-frame(Frame, relative(Base, _)), Decls),
    \+ memberchk(Base, Seen),
    relative_cycle(Base, Start, Decls, [Base|Seen]).

instruction_error(I, Names, Line, _{line: Line, arg: N, message: M}) :-
    functor(I, Name, Arity),
    (   \+ ( kb_rules:instruction(T, _), functor(T, Name, Arity) )
    ->  N = 0,
        format(string(M), "~w/~w is not an instruction of the language", [Name, Arity])
    ;   \+ has_semantics(I)
    ->  N = 0,
        format(string(M), "instruction ~w has no semantics (prec, post and how to do it) in the knowledge base", [Name])
    ;   kb_rules:instruction(I, syntax(Words)),
        member(Slot, Words), compound(Slot),
        Slot =.. [Type, Arg],
        slot_error(Type, Arg, Names, M)
    ->  I =.. [_|Args],
        once(( nth1(N, Args, A), A == Arg ))
    ).

has_semantics(I) :-
    \+ \+ clause(kb_rules:prec(I, _), _),
    \+ \+ clause(kb_rules:post(I, _), _),
    (   \+ \+ clause(kb_rules:robot_command(I, _), _)
    ->  true
    ;   \+ \+ clause(kb_rules:compound_action(I, _), _)
    ).

slot_error(frame, F, Names, M) :-
    \+ ( atom(F), memberchk(F-K, Names), frame_kind(K) ),
    format(string(M), "frame ~w is not declared (declare it with FRAME ~w AT (x, y, z))", [F, F]).
slot_error(width, W, _, M) :-
    b_getval(reprise_robot, Robot),           % check_program/3's
    memberchk(max_hand_opening = Max, Robot),
    width_error(W, Max, M).

width_error(W, Max, M) :-
    \+ (number(W), W >= 0, W =< Max),
    format(string(M), "hand opening ~w is out of range: the hand opens from 0 to ~w m", [W, Max]).

%!  widths_in_range(+Run, +Instruction) is semidet.
%
%   Every width Instruction gives is one the hand of Run's robot can open
%   to (as the checks of a program hold it): a recovery plans no step the
%   robot would refuse (a hand too closed, its goal an opening wider than
%   the hand).
widths_in_range(Run, I) :-
    robot_value(Run, max_hand_opening, Max),
    \+ ( kb_rules:instruction(I, syntax(Words)),
         member(width(W), Words),
         width_error(W, Max, _) ).

%!  normal_instruction(+Run, +Instruction, -Normal) is semidet.
%
%   Normal is Instruction with its places as frame names or xyz(X,Y,Z) and
%   its widths as numbers (recovery actions compute them: `P + xyz(..)`,
%   `S + grasp_clearance`).
normal_instruction(Run, I, Normal) :-
    kb_rules:instruction(T, syntax(Words)),
    functor(I, Name, Arity), functor(T, Name, Arity), !,
    I =.. [Name|Args],
    T =.. [Name|Vars],
    with_model(Run, [], maplist(normal_arg(Words), Vars, Args, NArgs)),
    Normal =.. [Name|NArgs].

normal_arg(Words, Var, A, N) :-
    member(Slot, Words), compound(Slot), Slot =.. [Type, V], V == Var, !,
    normal_slot(Type, A, N).
normal_arg(_, _, A, A).

normal_slot(frame, A, N) :- !, normal_place(A, N).
normal_slot(width, A, N) :- !, value(A, V), round4(V, N).
normal_slot(_, A, A).

%!  instruction_text(+Instruction, -Text:string) is det.
%
%   Instruction as the program would write it: `MOVE ARM TO pickup`.
instruction_text(I, Text) :-
    (   kb_rules:instruction(I, syntax(Words))
    ->  maplist(word_text, Words, Ts),
        atomic_list_concat(Ts, ' ', A),
        atom_string(A, Text)
    ;   format(string(Text), "~q", [I])
    ).

word_text(W, T) :-
    compound(W), !,
    arg(1, W, V),
    format(atom(T), "~W", [V, [quoted(true), spacing(next_argument)]]).
word_text(W, W).

%!  primitive(+Instruction) is semidet.
%
%   The robot does Instruction directly (it has a robot_command/2).
primitive(I) :-
    \+ \+ clause(kb_rules:robot_command(I, _), _).
