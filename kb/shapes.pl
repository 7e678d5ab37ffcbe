:- module(kb_shapes,
          [ clause_shape/2,         % +Kind, +Clause
            command_shape/3,        % +Run, +Instruction, +Command
            steps_shape/2,          % +CompoundAction, +Steps
            fact_fits/2,            % +Fact, -Problem
            finite/1                % @Number
          ]).
:- use_module(ops, [op(_, _, _)]).
:- use_module(library(lists), [member/2, subtract/3, nth1/3]).
:- use_module(library(apply), [maplist/2, maplist/3, include/3]).
:- use_module(library(error), [domain_error/2]).
:- use_module(settings, [kb_setting/2]).
:- use_module(world, [robot_value/3]).
:- use_module(vocabulary, [vocabulary_goal/2]).
:- use_module(language, [declaration_word/1, slot_type/1]).
:- use_module(rules, []).

/** <module> The shape of each kind of knowledge, as everything that reads it relies on

A clause is refused when it is added (422, naming the part that is wrong)
unless it has the shape that every consumer of its kind relies on: the
program parser, the monitor, the recovery planner, coverage, campaigns
and the dashboard. A stored rule that no longer has it is taken out when
the service starts (kb_rulebase reads it again through here).

  - instruction(I, syntax(Words)): I a name or a term whose arguments are
    distinct variables; Words 1 to max_instruction_words keywords and
    slots, the first a keyword; a keyword is capitals, digits and `_`
    (as the parser reads a word), the first never a declaration's word
    (FRAME, ...); a slot is frame(V) or width(V), each argument of I in
    exactly one slot; and I is not a recovery action's name
    (compute/1, revise/1, forget/1, resume/1, stop/1).
  - prec(I, Conditions), the conditions of sensor rules and recovery
    rules: lists written out, no condition a variable.
  - post(I, Effects): add(F), del(F), upd(A = V) (A an atom) and
    if C then [...] else [...], written out in the head; F a fact.
  - sensor_rule(Name, if Conditions then Fact), recovery_rule(Name,
    to_obtain Goals when Conditions do Actions): Name an atom, the lists
    written out; a conclusion or goal is a fact (`not F` for a goal);
    resume(W) names retry, next or at(Label).
  - robot_command(I, Command): Command written in the head as
    `_{op: move, target: T, directly: D}` or `_{op: hand, width: W,
    grip: G}`; what its body computes is checked as a run uses it
    (command_shape/3), as are the steps a compound_action/2 computes
    (steps_shape/2).
  - sensed_attribute(A), watched_during(A): A an atom; tolerance(A, S):
    S a setting of numbers; wording(F, Words): at most 12 strings and
    variables; knowing_that(K): see knowledge_head/1.

    ?- catch(clause_shape(instruction, instruction(h2e, syntax([]))), E, true).
    E = error(domain_error(rule_shape, "instruction h2e: its syntax has no words ..."), _).
*/

%!  clause_shape(+Kind, +Clause) is det.
%
%   Clause, a clause of knowledge of Kind as read, has the shape every
%   consumer of its kind relies on.
%
%   @error domain_error(rule_shape, Message), Message naming the clause and
%   what is wrong with it (or an older domain error of that kind).
clause_shape(Kind, (Head :- _)) :-
    kind_has_body(Kind, false), !,
    functor(Head, Name, Arity),
    format(atom(What), "~w/~w is a fact: it has no body (its conditions go in its lists)",
           [Name, Arity]),
    domain_error(rule_without_body, What).
clause_shape(Kind, (Head :- _)) :- !,
    head_shape(Kind, Head).
clause_shape(Kind, Head) :-
    head_shape(Kind, Head).

% The kinds that are facts (no body): all their meaning is in their lists.
kind_has_body(instruction, false).
kind_has_body(sensed_attribute, false).
kind_has_body(watched_during, false).
kind_has_body(tolerance, false).
kind_has_body(sensor_rule, false).
kind_has_body(recovery_rule, false).
kind_has_body(wording, false).

head_shape(instruction, instruction(I, Syntax)) :- !,
    instruction_shape(I, Syntax).
head_shape(precondition, prec(I, Conditions)) :- !,
    instruction_head(prec, I),
    (   is_list(Conditions) -> true ; domain_error(precondition_list, Conditions) ),
    conditions_shape(prec(I), Conditions).
head_shape(postcondition, post(I, Effects)) :- !,
    instruction_head(post, I),
    (   effects_written(Effects) -> true ; domain_error(postcondition_effects, Effects) ).
head_shape(robot_command, robot_command(I, Command)) :- !,
    instruction_head(robot_command, I),
    command_written(I, Command).
head_shape(compound_action, compound_action(C, Steps)) :- !,
    instruction_head(compound_action, C),
    (   var(Steps) -> true                  % its body computes them: steps_shape/2 as it runs
    ;   is_list(Steps) -> true
    ;   shape_error("compound action ~q: its steps are a list of actions, not ~q", [C, Steps])
    ).
head_shape(recovery_rule, T) :- !,
    (   T = recovery_rule(Name, to_obtain G when S do R),
        atom(Name), is_list(G), is_list(S), is_list(R)
    ->  true
    ;   domain_error(recovery_rule_shape, T)
    ),
    maplist(goal_shape(recovery_rule(Name)), G),
    conditions_shape(recovery_rule(Name), S),
    maplist(action_shape(recovery_rule(Name)), R).
head_shape(sensor_rule, T) :- !,
    (   T = sensor_rule(Name, if D then C), atom(Name), is_list(D), callable(C)
    ->  true
    ;   domain_error(sensor_rule_shape, T)
    ),
    conditions_shape(sensor_rule(Name), D),
    fact_shape(sensor_rule(Name), "its conclusion", C).
head_shape(knowing_that, knowing_that(K)) :- !,
    knowledge_head(K).
head_shape(wording, wording(_, Words)) :- !,
    (   is_list(Words), length(Words, N), N =< 12, forall(member(W, Words), ( string(W) ; var(W) ))
    ->  true
    ;   domain_error(wording_words, Words)
    ).
head_shape(tolerance, tolerance(A, Setting)) :- !,
    (   atom(A), atom(Setting), catch(kb_setting(Setting, V), _, fail), number(V)
    ->  true
    ;   domain_error(tolerance_setting, tolerance(A, Setting))
    ).
head_shape(fact_form, fact_form(F)) :- !,
    (   F = (A = K), atom(A)
    ->  Kinds = [K]
    ;   callable(F), \+ F = (_ = _), F =.. [_|Kinds]
    ->  true
    ;   shape_error("fact_form(~q): a form is Attribute = Kind or a term of kinds", [F])
    ),
    (   forall(member(K1, Kinds), ( atom(K1), value_kind(K1) ))
    ->  true
    ;   shape_error("fact_form(~q): each value's kind is place, number, name or any", [F])
    ).
head_shape(Kind, Head) :-
    memberchk(Kind, [sensed_attribute, watched_during]), !,
    arg(1, Head, A),
    (   atom(A) -> true
    ;   shape_error("~w(~q): an attribute is an atom (arm, object_held, ...)", [Kind, A])
    ).
head_shape(_, _).

shape_error(Format, Args0) :-
    copy_term(Args0, Args1),
    numbervars(Args1, 0, _),
    maplist(said_in, Args1, Args),
    format(string(Message), Format, Args),
    domain_error(rule_shape, Message).

% Where a problem is, as a person reads it.
said_in(In, Said) :-
    (   nonvar(In), In = recovery_rule(N) -> format(atom(Said), "recovery rule ~q", [N])
    ;   nonvar(In), In = sensor_rule(N) -> format(atom(Said), "sensor rule ~q", [N])
    ;   nonvar(In), In = prec(I) -> format(atom(Said), "the precondition of ~q", [I])
    ;   Said = In
    ).

% ---------------------------------------------------------------------
% Instructions: how they are written
% ---------------------------------------------------------------------

instruction_shape(I, Syntax) :-
    instruction_head(instruction, I),
    I =.. [_|Args],
    (   Syntax = syntax(Words), is_list(Words)
    ->  true
    ;   shape_error("instruction ~q: its syntax is written syntax([Word, ...]), not ~q", [I, Syntax])
    ),
    kb_setting(max_instruction_words, Max),
    length(Words, N),
    (   N == 0
    ->  shape_error("instruction ~q: its syntax has no words: a line of a program starts with a keyword", [I])
    ;   N > Max
    ->  shape_error("instruction ~q: ~d words; an instruction is written in at most ~d (max_instruction_words)", [I, N, Max])
    ;   true
    ),
    Words = [First|_],
    (   atom(First)
    ->  true
    ;   shape_error("instruction ~q: its first word is ~q; a line of a program starts with a keyword ('MOVE', ...)", [I, First])
    ),
    (   declaration_word(First)
    ->  shape_error("instruction ~q: ~w starts a declaration: an instruction cannot start with it", [I, First])
    ;   true
    ),
    maplist(word_shape(I, Args), Words),
    forall(member(A, Args),
           (   include(slot_of(A), Words, [_])
           ->  true
           ;   shape_error("instruction ~q: each of its arguments is written in exactly one slot (frame(F), width(D))", [I])
           )).

word_shape(I, _, W) :-
    atom(W), !,
    (   keyword(W)
    ->  true
    ;   shape_error("instruction ~q: keyword ~q is written in capitals, digits and _, at most 32 characters, starting with a capital (as a program writes it)", [I, W])
    ).
word_shape(I, Args, W) :-
    (   compound(W), compound_name_arity(W, Type, 1), slot_type(Type)
    ->  arg(1, W, V),
        (   var(V), member(A, Args), A == V
        ->  true
        ;   shape_error("instruction ~q: slot ~q names none of its arguments", [I, W])
        )
    ;   findall(T, slot_type(T), Types),
        atomic_list_concat(Types, '(V), ', Said),
        shape_error("instruction ~q: ~q is neither a keyword nor a slot (~w(V))", [I, W, Said])
    ).

slot_of(A, W) :- compound(W), arg(1, W, V), V == A.

keyword(W) :-
    atom_codes(W, [C|Cs]),
    length(Cs, N), N < 32,
    capital(C),
    forall(member(D, Cs), ( capital(D) ; digit(D) ; D == 0'_ )).

capital(C) :- between(0'A, 0'Z, C).
digit(C) :- between(0'0, 0'9, C).

% The head of an instruction: a name, or a term whose arguments are
% distinct variables (its slots bind them); never the name of a recovery
% action.
instruction_head(Kind, I) :-
    (   var(I)
    ->  shape_error("~w: the instruction is a variable: say which instruction it is about", [Kind])
    ;   ( \+ callable(I) ; not_a_fact(I) ; I = (_ = _) )
    ->  shape_error("~w: ~q is not an instruction (a name, or a name with arguments)", [Kind, I])
    ;   functor(I, F, A), kb_setting(max_instruction_arity, Max), A > Max
    ->  shape_error("~w: instruction ~w/~d has more than ~d arguments (max_instruction_arity)", [Kind, F, A, Max])
    ;   functor(I, F, A), recovery_action_name(F, A)
    ->  shape_error("~w: ~w/~d is a recovery action, not an instruction", [Kind, F, A])
    ;   Kind == instruction, I =.. [_|Args], \+ distinct_variables(Args)
    ->  shape_error("instruction ~q: its arguments are distinct variables, each filled by a slot", [I])
    ;   true
    ).

distinct_variables(Args) :-
    maplist(var, Args),
    sort(Args, Sorted),
    length(Args, N), length(Sorted, N).

recovery_action_name(compute, 1).
recovery_action_name(revise, 1).
recovery_action_name(forget, 1).
recovery_action_name(resume, 1).
recovery_action_name(stop, 1).

% ---------------------------------------------------------------------
% Facts, conditions, goals, actions
% ---------------------------------------------------------------------

% A fact a model may hold: a flag (clear_hand), Attribute = Value with an
% atom for the attribute, or a term; never a condition of the rule
% language or a control construct.
fact_shape(In, What, F) :-
    (   var(F)
    ->  shape_error("~w: ~w is a variable, not a fact", [In, What])
    ;   \+ callable(F)
    ->  shape_error("~w: ~w ~q is not a fact (a name, Attribute = Value, or a term)", [In, What, F])
    ;   F = (A = _), \+ atom(A)
    ->  shape_error("~w: ~w ~q: the attribute of Attribute = Value is an atom", [In, What, F])
    ;   not_a_fact(F)
    ->  functor(F, N, Ar),
        shape_error("~w: ~w is ~w/~d, a condition or control of the rule language, not a fact", [In, What, N, Ar])
    ;   true
    ).

not_a_fact(not _).
not_a_fact(\+ _).
not_a_fact((_, _)).
not_a_fact((_ ; _)).
not_a_fact((_ -> _)).
not_a_fact((_ *-> _)).
not_a_fact((_ :- _)).
not_a_fact(_ is _).
not_a_fact(C) :- memberchk(C, [_ < _, _ > _, _ =< _, _ >= _, _ =:= _, _ =\= _]).

conditions_shape(In, Conditions) :-
    (   member(C, Conditions), ( var(C) ; C = (not V), var(V) )
    ->  shape_error("~w: a condition is a variable: conditions are written out (a fact, not F, a comparison, knowledge)", [In])
    ;   true
    ).

% A goal of a recovery rule: a fact, or not F; a variable is a goal about
% anything (a rule that applies to every discrepancy).
goal_shape(_, G) :- var(G), !.
goal_shape(In, not F) :- !,
    fact_shape(In, "a goal", F).
goal_shape(In, G) :-
    fact_shape(In, "a goal", G).

action_shape(In, A) :-
    (   nonvar(A), A = resume(W), nonvar(W), \+ resume_point(W)
    ->  shape_error("~w: resume(~q): it resumes at retry, next or at(Label)", [In, W])
    ;   true
    ).

resume_point(retry).
resume_point(next).
resume_point(at(L)) :- ( var(L) ; atom(L) ), !.

% The effects of a postcondition are written out in its head (what it may
% change is known before it runs); its body only computes values.
effects_written(Effects) :-
    is_list(Effects),
    maplist(effect_written, Effects).

effect_written(E) :- var(E), !, fail.
effect_written(add(F)) :- !, effect_fact(F).
effect_written(del(F)) :- !, effect_fact(F).
effect_written(upd(A = _)) :- !, atom(A).
effect_written(if _ then T else E) :- !, effects_written(T), effects_written(E).
effect_written(if _ then T) :- effects_written(T).

effect_fact(F) :-
    callable(F),
    \+ not_a_fact(F),
    (   F = (A = _) -> atom(A) ; true ).

% What knowledge may be about: not a variable (knowing_that(_) would make
% anything hold), not a model fact written as `Attribute = Value`, not a
% word of the vocabulary or a condition of the rule language.
knowledge_head(K) :-
    (   var(K)
    ->  domain_error(knowing_that_head, "a variable: knowledge must say what it is about")
    ;   \+ callable(K)
    ->  domain_error(knowing_that_head, K)
    ;   K = (_ = _)
    ->  domain_error(knowing_that_head, "Attribute = Value is a model fact: the sensors and the semantics decide it, not knowledge")
    ;   ( not_a_fact(K) ; vocabulary_goal(K, _) )
    ->  functor(K, N, A),
        format(atom(M), "~w/~w is a word of the rule vocabulary or a condition", [N, A]),
        domain_error(knowing_that_head, M)
    ;   true
    ).

% ---------------------------------------------------------------------
% Facts against their forms
% ---------------------------------------------------------------------

value_kind(place).
value_kind(number).
value_kind(name).
value_kind(any).

%!  fact_fits(+Fact, -Problem) is det.
%
%   Problem is `none` when Fact has the form the knowledge declares for it
%   (fact_form/1: arm = place, part_placed(name, place), ...), or has none;
%   else a text saying which value is not of its kind.
fact_fits(F, Problem) :-
    (   callable(F),
        (   F = (A = V), atom(A)
        ->  Form = (A = K), Values = [V], clause(kb_rules:fact_form(Form), true), Kinds = [K]
        ;   functor(F, N, Ar), functor(Form, N, Ar),
            clause(kb_rules:fact_form(Form), true),
            F =.. [_|Values], Form =.. [_|Kinds]
        ),
        nth1(I, Kinds, Kind), nth1(I, Values, Value),
        \+ of_kind(Kind, Value)
    ->  kind_said(Kind, Said),
        format(string(Problem), "~W: ~W is not a ~w (~w)",
               [F, [quoted(true), max_depth(6)], Value, [quoted(true), max_depth(4)], Kind, Said])
    ;   Problem = none
    ).

of_kind(any, _).
of_kind(name, V) :- atom(V).
of_kind(number, V) :- finite(V).
of_kind(place, V) :- atom(V), !.
of_kind(place, xyz(X, Y, Z)) :- finite(X), finite(Y), finite(Z).

kind_said(place, "a frame's name, or xyz(X, Y, Z) of three numbers less than a million in size").
kind_said(number, "a number less than a million in size").
kind_said(name, "an atom").
kind_said(any, "anything").

% ---------------------------------------------------------------------
% What the robot is told
% ---------------------------------------------------------------------

% A robot command is written in the head (what the robot is told to do
% is known before the rule runs; its body computes the values).
command_written(I, Command) :-
    (   is_dict(Command), dict_pairs(Command, _, Pairs), memberchk(op-Op, Pairs), atom(Op),
        command_keys(Op, Keys)
    ->  findall(K, member(K-_, Pairs), Have),
        (   subtract(Keys, Have, []), subtract(Have, Keys, [])
        ->  true
        ;   atomic_list_concat(Keys, ', ', Said),
            shape_error("robot_command of ~q: a ~w command has the keys ~w, and no others", [I, Op, Said])
        )
    ;   findall(Op, command_keys(Op, _), Ops),
        atomic_list_concat(Ops, ' or ', Said),
        shape_error("robot_command of ~q: the command is a dict written in the head, _{op: Op, ...} with Op ~w (_{op: move, target: [X, Y, Z], directly: @(false)}, _{op: hand, width: W, grip: @(true)})", [I, Said])
    ).

command_keys(move, [op, target, directly]).
command_keys(hand, [op, width, grip]).

%!  command_shape(+Run, +Instruction, +Command) is det.
%
%   Command, as the robot_command/2 of Instruction computed it, is one the
%   robot of Run can carry out: a move to three finite numbers, straight
%   or not, or a hand opening within its hand's range, gripping or not.
%
%   @error domain_error(robot_command, Message) naming the instruction.
command_shape(Run, I, Command) :-
    robot_value(Run, max_hand_opening, Max),
    (   is_dict(Command), get_dict(op, Command, Op), command_values(Op, Max, Command)
    ->  true
    ;   format(string(M), "robot_command of ~W gave ~W: a move is to [X, Y, Z], three numbers, directly @(true) or @(false); a hand opening from 0 to ~w m, grip @(true) or @(false)",
               [I, [quoted(true), max_depth(6)], Command, [quoted(true), max_depth(8)], Max]),
        domain_error(robot_command, M)
    ).

command_values(move, _, C) :-
    get_dict(target, C, [X, Y, Z]),
    maplist(finite, [X, Y, Z]),
    get_dict(directly, C, D), boolean(D).
command_values(hand, Max, C) :-
    get_dict(width, C, W), finite(W),
    W >= 0, W =< Max,
    get_dict(grip, C, G), boolean(G).

%!  finite(@X) is semidet.
%
%   X is a number the cell can use: not NaN nor infinite, and less than a
%   million (metres, seconds, sizes) in size, so arithmetic on it stays finite.
finite(X) :- number(X), X =:= X, abs(X) < 1.0e6.

boolean(@(B)) :- memberchk(B, [true, false]).

%!  steps_shape(+Action, +Steps) is det.
%
%   Steps, as the compound_action/2 of Action computed them, are a list of
%   instructions and compound actions.
%
%   @error domain_error(compound_action, Message) naming the action.
steps_shape(A, Steps) :-
    kb_setting(max_compound_steps, Max),
    (   is_list(Steps), length(Steps, N), N > Max
    ->  format(string(M), "compound action ~W gave ~D steps: at most ~D (max_compound_steps)",
               [A, [quoted(true), max_depth(6)], N, Max]),
        domain_error(compound_action, M)
    ;   is_list(Steps), forall(member(S, Steps), known_step(S))
    ->  true
    ;   format(string(M), "compound action ~W gave the steps ~W: each step is an instruction or a compound action",
               [A, [quoted(true), max_depth(6)], Steps, [quoted(true), max_depth(8)]]),
        domain_error(compound_action, M)
    ).

known_step(S) :-
    callable(S),
    functor(S, F, N), functor(T, F, N),
    (   clause(kb_rules:instruction(T, _), true)
    ;   clause(kb_rules:compound_action(T, _), _)
    ), !.
